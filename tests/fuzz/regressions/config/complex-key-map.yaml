stage:
  {name: x}: {name: two}
