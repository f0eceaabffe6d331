# README 'Making the agent learn' 24., third candidate (the fourth adds demonstration_dropout.patch)
sim:
  reward:
    drowsy_band_always: false
agent:
  demonstrations:
    expert: idm-aware
  theta_dropout: 0.5
