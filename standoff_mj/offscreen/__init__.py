"""Off-screen rendering with MuJoCo: the OpenGL backend (checks, probes, one clear error)
and the GL context and buffers one renderer owns.

A layer below both of its users: the rendered camera (:mod:`standoff_mj.sensing.rendered`,
a sensor in the loop) and the views (:mod:`standoff_mj.viz.render`, videos and stills), so
a sensor never imports from the views.
"""
