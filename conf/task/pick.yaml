name: pick
commands: null
