"""Shared test set-up: meshes are cached in a per-session temporary directory."""

import os
import tempfile

# Keep test meshes out of the source tree's meshes/ cache (set before screenfem is imported).
os.environ.setdefault("SCREENFEM_MESH_CACHE", tempfile.mkdtemp(prefix="screenfem-meshes-"))
