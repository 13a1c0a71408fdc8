name: all
commands: null
