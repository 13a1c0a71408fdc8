name: pick
