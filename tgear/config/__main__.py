"""``python -m tgear.config > docs/config.md``: the config reference."""

from tgear.config.schema import schema_markdown

print(schema_markdown())
