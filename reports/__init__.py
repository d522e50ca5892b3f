"""Run records, metrics, tables and figures. Reads run directories, never live objects."""
