# paper profile: the full reproduction (`make paper`). Only changes are listed.
synth:
  subjects: 10
  trials: 2
  minutes: 120.0
cnm:
  configs: null              # all 66 candidate configurations
