%YAML:1.0
---
# A three-tone warm map (classic cel look): shadow, mid tone, highlight.
name: warm-three-tone
levels:
  - [90, 40, 30]
  - [200, 120, 80]
  - [255, 220, 170]
