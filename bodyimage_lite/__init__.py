"""bodyimage_lite: a teaching kit reproducing Laflaquiere & Hafner (2019), self-supervised body image acquisition."""

__version__ = "0.1.0"
