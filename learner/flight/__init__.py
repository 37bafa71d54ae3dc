"""The MAVLink flight backend and the pilot that flies a trained agent through a vehicle."""
