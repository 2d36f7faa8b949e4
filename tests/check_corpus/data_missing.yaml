# expect: 5 data: data file 'data/missing.emi' not found
name: corpus
robots:
  - id: R1
    source: {emi: data/missing.emi}
