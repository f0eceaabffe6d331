# README 'Making the agent learn' 24., first candidate (and its blind twins): the band follows the driver, idm-aware expert
sim:
  reward:
    drowsy_band_always: false
agent:
  demonstrations:
    expert: idm-aware
