stage:
  nmae: typo
