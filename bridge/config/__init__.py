"""The configuration file (TOML), validated: every error names the file, the key and the problem.

Precedence, in one place (``resolve``): command-line flags > environment variables
(``SLIPPER_BRIDGE_<SECTION>_<KEY>``) > file > defaults. The file is parsed with tomllib, never
evaluated. Unknown keys are errors, not silently ignored. The file carries ``version``; older
versions are migrated on load (``MIGRATIONS``), newer ones are refused with a clear message.

The package's modules, one job each: ``schema`` (the sections, keys, defaults and docs),
``migrate`` (older versions), ``load`` (file, environment, flags) and ``edit`` (writing a
file, editing the user's in place). What a key is and the checks keys name are
``bridge.core.keys``; each output's ``[sinks.NAME]`` section is its sink module's, found through
``bridge.sinks.registry``. This module is its public interface.
"""

from bridge.config.edit import Upgrade, save_values, to_toml, upgrade_file, upgraded_text
from bridge.config.load import (
    CONFIG_FILE,
    ENV_PREFIX,
    backup_path,
    env_name,
    env_overrides,
    load_config,
    resolve,
    set_values,
    with_overrides,
)
from bridge.config.migrate import CONFIG_VERSION, MIGRATIONS, SINKS_TABLE, migrate, upgrade_notes
from bridge.config.schema import (
    ENDPOINT,
    Config,
    DashboardConfig,
    EstimatorConfig,
    LocomotionConfig,
    OscQueryConfig,
    PosesConfig,
    SourceConfig,
    UiConfig,
    defaults,
    section_key,
    section_types,
)
from bridge.sinks.common import BodyConfig

__all__ = [
    "CONFIG_FILE",
    "CONFIG_VERSION",
    "ENDPOINT",
    "ENV_PREFIX",
    "MIGRATIONS",
    "SINKS_TABLE",
    "BodyConfig",
    "Config",
    "DashboardConfig",
    "EstimatorConfig",
    "LocomotionConfig",
    "OscQueryConfig",
    "PosesConfig",
    "SourceConfig",
    "UiConfig",
    "Upgrade",
    "backup_path",
    "defaults",
    "env_name",
    "env_overrides",
    "load_config",
    "migrate",
    "resolve",
    "save_values",
    "section_key",
    "section_types",
    "set_values",
    "to_toml",
    "upgrade_file",
    "upgrade_notes",
    "upgraded_text",
    "with_overrides",
]
