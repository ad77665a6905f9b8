"""What a flight stack does on board: parameters, cascaded control, mixer, modes and primitives."""
