"""The MAVLink microservices of a link, one module each."""
