//! Problem files (TOML) — placeholder.
