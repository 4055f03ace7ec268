"""plans and jobs carry the id of the API key that made them (NULL when the server runs without
keys): with keys configured, a key reads, polls and deletes only its own plans and jobs.

Revision ID: 0005
Revises: 0004
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    for table in ("plans", "jobs"):
        with op.batch_alter_table(table) as batch:
            batch.add_column(sa.Column("api_key_id", sa.String(64)))


def downgrade() -> None:
    for table in ("plans", "jobs"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("api_key_id")
