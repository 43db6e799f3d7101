"""The lfd-arena log format: MCAP schemas, writer, reader, audit and replay."""
