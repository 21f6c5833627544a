"""The bundled scenarios (package data: *.toml here, Zenoh configs in zenoh/)."""
