# expect: 5 unknown-model: unknown robot model 'KR300' (known: KR16, KR30, KR30-3)
name: corpus
robots:
  - id: R1
    model: KR300
    source: {emi: data/move.emi}
