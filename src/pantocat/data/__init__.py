"""Reference data files (TOML) of pantocat."""
