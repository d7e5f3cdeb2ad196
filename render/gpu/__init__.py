"""Everything on a moderngl context: the paper's shadow-map summation with bit decomposition.

``renderer.Renderer`` is the facade; the passes it runs live in the other modules here.
"""
