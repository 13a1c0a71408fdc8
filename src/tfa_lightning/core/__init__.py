"""The ground floor every layer reads: the vocabulary and commands, the seed ranges, and the
small shared helpers (atomic files, checkpoints, images, worker pools, video)."""
