# README 'Making the agent learn' 24., fifth candidate (and its blind twins): the band follows the
# driver, the reaction cue in the observation, the idm-reactive expert
sim:
  reward:
    drowsy_band_always: false
  observation:
    reaction_cue_s: 10.0
agent:
  demonstrations:
    expert: idm-reactive
