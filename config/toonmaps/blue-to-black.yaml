%YAML:1.0
---
# The paper's blue-to-black stepwise toon map (§4.2), the renderer's built-in default.
# Level k shades pixels whose n·ℓ lies in [k/N, (k+1)/N); n·ℓ <= 0 takes level 0.
# RGB, 0..255 display values, darkest first; 1 to 256 levels.
name: blue-to-black
levels:
  - [0, 0, 0]
  - [16, 28, 92]
  - [36, 72, 170]
  - [80, 136, 230]
  - [170, 205, 255]
