# The embedded default: the whole stage simulated (hub emulator, 4 cameras, sync), the
# procedural performer. See docs/configuration.md for every key.
stage:
  name: sim-stage
