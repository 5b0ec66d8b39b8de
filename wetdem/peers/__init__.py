"""The peer codes, LIGGGHTS and YADE, run on wetdem's scenes (docs/peers.md): ``liggghts.run_liggghts`` and
``yade.run_yade`` time a packing file's scene, ``check_damping_convention`` and ``check_capillary`` read
each code's contact law and bridge back. Each needs its code installed (Debian: ``liggghts``, ``yade``)."""
