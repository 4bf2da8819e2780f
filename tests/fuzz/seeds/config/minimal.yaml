stage:
  name: s
