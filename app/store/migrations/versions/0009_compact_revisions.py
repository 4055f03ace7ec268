"""small revisions (issue #29 item 1): revisions are stored in their compact form
(``app/store/revisions_compact.py``: the arrays as packed integers, the rest of the route by
reference to the plan) inside the same ``revision_json`` column, and removed by their own
retention (the last N of each plan plus the whole history for a set time), which needs an
index on ``created_at``.

Additive: rows stored before keep their full revision and are read as before.

Revision ID: 0009
Revises: 0008
"""

from __future__ import annotations

from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_index("ix_revisions_created", "revisions", ["created_at"])


def downgrade() -> None:
    op.drop_index("ix_revisions_created", table_name="revisions")
