"""Configuration layer: the schema of every key (:mod:`tgear.config.schema`) and the
loader of TOML files and overrides (:mod:`tgear.config.loader`). Everything
above it takes a validated, immutable, SI :class:`Config`.
"""

from tgear.config.loader import (Config, Section, default_config_path, dump_toml, load_config,
                                 loads_config, parse_override)
from tgear.config.schema import (OPTIONAL_SECTIONS, REQUIRED, SCHEMA, TOP_KEYS, ConfigError, Key,
                                 schema_markdown)

__all__ = ["Config", "ConfigError", "Key", "Section", "SCHEMA", "OPTIONAL_SECTIONS", "REQUIRED",
           "TOP_KEYS", "default_config_path", "dump_toml", "load_config", "loads_config",
           "parse_override", "schema_markdown"]
