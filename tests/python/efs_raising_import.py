"""An --import that raises (efs-env/tests/gym_bridge.rs)."""

raise ValueError("this module refuses to load")
