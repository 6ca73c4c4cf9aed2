"""RLSFI beamformer design for head-mounted microphone arrays."""
