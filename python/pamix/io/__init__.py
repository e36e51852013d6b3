"""Files: model files (:mod:`.modelfile`, TOML) and result files (:mod:`.results`, JSON)."""
