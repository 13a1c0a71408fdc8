# No disturbances (training, benign evaluation).
kinds: []
