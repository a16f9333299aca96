"""omnipolar.service: the appliance's web service (FastAPI) and its page.

    from omnipolar.service import Settings, create_app
    app = create_app(Settings(data_dir="/tmp/omnipolar"))   # serve with uvicorn

``omnipolar serve`` runs it (see cli.py). The API is documented at /docs and /openapi.json.
The names load on first use, so that the store alone imports without the web framework.
"""

__all__ = ["Settings", "create_app", "default_data_dir"]


def __getattr__(name: str):
    if name == "create_app":
        from .app import create_app

        return create_app
    if name in ("Settings", "default_data_dir"):
        from . import settings

        return getattr(settings, name)
    raise AttributeError(f"module 'omnipolar.service' has no attribute {name!r}")
