"""Size caps shared by the message codec and the cloud file readers (no imports: cheap to load)."""

MAX_PAYLOAD_BYTES = 64 * 1024 * 1024    # one message's payload, and one cloud file read from disk
