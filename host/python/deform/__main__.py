"""python -m deform: the library's version and the context it would use."""
from . import Context, version

with Context() as ctx:
    print("libdeform %s: %s" % (version, ctx))
