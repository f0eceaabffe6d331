"""The DQN family (DQN, Double-DQN, Dueling-DQN, DD-DQN) and the ``train-agent`` stage."""
