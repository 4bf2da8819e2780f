stageage: {name: t×.c3d, rate_hz: 100, loop: false}
cameras:
  - {name: a, backend: aravis, device: Aravis-Fake-2, width: 512, height: 5, video: png, flush_interval_ms: 250}: {name: two}
markers: {bac/end: ck, file: ta,bvh-playback,,,,,,,,,,,,,,,,Fake-1, widt0}
