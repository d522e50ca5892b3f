import os
import tempfile

# Keep built networks and caches of the test session out of the user's home cache, but
# share them across tests so netconvert runs once per network.
os.environ.setdefault("OIH_CACHE", os.path.join(tempfile.gettempdir(), "oih-test-cache"))
os.environ.setdefault("MPLBACKEND", "Agg")
