//! C3D: reading and writing (being written; see the Ingest issue).
