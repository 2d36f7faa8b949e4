# expect: 5 energy-model-missing: names no energy_model
name: corpus
options: {objective: energy}
robots:
  - id: R1
    model: KR30-3
    source: {samples: [[0, -90, 90, 0, -90, 0], [0.1, -90, 90, 0, -90, 0]]}
