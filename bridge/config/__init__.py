"""The configuration file (TOML), validated: every error names the file, the key and the problem.

Precedence, in one place (``resolve``): command-line flags > environment variables
(``SLIPPER_BRIDGE_<SECTION>_<KEY>``) > file > defaults. The file is parsed with tomllib, never
evaluated. Unknown keys are errors, not silently ignored. The file carries ``version``; older
versions are migrated on load (``MIGRATIONS``), newer ones are refused with a clear message.

The package's modules, one job each: ``schema`` (the sections, keys, defaults and docs),
``checks`` (what a value must be), ``outputs`` (each output's keys and factory, by name),
``migrate`` (older versions), ``load`` (file, environment,
flags) and ``edit`` (writing a file, editing the user's in place). This module is its public
interface.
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
from bridge.config.outputs import (
    ENDPOINT,
    SINK_KINDS,
    SinkContext,
    SinkKind,
    VMCConfig,
    VMTConfig,
    VRChatConfig,
)
from bridge.config.schema import (
    BodyConfig,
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

__all__ = [
    "CONFIG_FILE",
    "CONFIG_VERSION",
    "ENDPOINT",
    "ENV_PREFIX",
    "MIGRATIONS",
    "SINKS_TABLE",
    "SINK_KINDS",
    "BodyConfig",
    "Config",
    "DashboardConfig",
    "EstimatorConfig",
    "LocomotionConfig",
    "OscQueryConfig",
    "PosesConfig",
    "SinkContext",
    "SinkKind",
    "SourceConfig",
    "UiConfig",
    "Upgrade",
    "VMCConfig",
    "VMTConfig",
    "VRChatConfig",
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
