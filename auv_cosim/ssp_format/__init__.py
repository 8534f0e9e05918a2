"""The SSP 1.0 format: reading an archive and its SystemStructure.ssd (reader), the archive's safety checks and
budget (archive), and units and unit conversions (units). Knows nothing of the project's systems."""
