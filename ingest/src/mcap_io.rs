//! MCAP trials: gaitlab's JSON schemas in and out, foreign MCAPs listed (being written).
