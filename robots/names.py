"""The thesis' bodies, the servo models and the physics presets, in a module that imports
nothing: the body files and the MJCF writer use these, and the service, the CLI and the
dashboard list them without loading the physics."""

#: The thesis' six bodies, in the order its tables and figures list them.
THESIS_BODIES = ("spider", "gecko", "snake", "babyA", "babyB", "6677")
#: The servo models a body's hinges can be driven by (see :mod:`robots.mjcf`).
SERVO_MODELS = ("position", "revolve")
#: The physics presets an experiment can run in (see :data:`robots.mjcf.PHYSICS_PRESETS`).
PHYSICS_NAMES = ("thesis", "fast")
