"""dnarig: read, write and evaluate MetaHuman DNA rigs in plain Python + numpy."""
