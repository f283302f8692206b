"""UDP MAVLink links of one simulated airship (GCS, API, companion), each on its own socket,
with per-link framing counters, optional MAVLink 2 signing and .tlog recording."""
