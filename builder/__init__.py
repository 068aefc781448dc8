"""orbit_builder: the build side of ORBIT (installed from the top-level ``builder/`` folder).

It turns metadata into pixels: the streaming render pipeline (decode a 360°
source once, project every clip that uses it, encode), and the tools benchmark
maintainers use to author releases.
"""
