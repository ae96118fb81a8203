"""Joint-level controllers: per-joint PID and optional feed-forward."""
