"""The web ground station (`tidehold-gcs web`): a viser 3D scene, MAVLink controls, live plots from Zenoh."""
