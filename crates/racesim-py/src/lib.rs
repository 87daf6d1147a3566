//! Python bindings for racesim (filled in by the bindings issue).
