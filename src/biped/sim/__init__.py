"""The MuJoCo simulation: physics accessors, recorded trajectories, rendering."""
