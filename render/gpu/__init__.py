"""Everything on a moderngl context: the paper's shadow-map summation with bit decomposition.

``renderer.Renderer`` is the facade: it plans a request once (``request``) and runs the passes,
each handed its inputs:

- ``receivers``: the camera's G-buffer or the probe points (and the scene's triangles);
- ``occluders`` and ``receiver_queue``: the faces that can block the sky, their ceilings, and the
  receivers ordered by what they may see;
- ``light_frames`` and ``shadow_maps``: each element's orthographic map, drawn into an atlas;
- ``visibility``: H_k per receiver and element as bits, kept as a ``Visibility``;
- ``accumulation`` and ``summation``: the four modes' arithmetic and their passes;
- ``refinement``: the probes' edge refinement; ``kept_sums``: what is kept between requests;
- ``resources`` (programs, dispatches, shared limits), ``settings``, ``results``; shaders in
  ``shaders/``.
"""
