"""The task: push/pull phases and rests (the phase clock), the hand path, muscle-group loads."""
