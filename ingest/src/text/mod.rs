//! Text formats: OpenSim TRC and MOT/STO, force-plate CSV (being written; see the Ingest issue).
