# expect: 7 limit-nonpositive: joint 3 acceleration limit is -500 °/s²: it must be > 0
name: corpus
robots:
  - id: R1
    source: {emi: data/move.emi}
    joints:
      3: {max_acceleration_deg_s2: -500}
