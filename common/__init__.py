"""What every layer shares and nothing else: input checks (:mod:`common.checks`), atomic file writes
(:mod:`common.files`) and the thermal vocabulary of both engines (time schemes, their errors, room
temperature). Standard library and numpy only; it imports no other package of the project."""
