"""plans and jobs: the schema of the first release (stores made before migrations had it too,
so an existing table is adopted, not recreated).

Revision ID: 0001
Revises:
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    have = set(sa.inspect(op.get_bind()).get_table_names())
    if "plans" not in have:
        op.create_table(
            "plans",
            sa.Column("id", sa.String(64), primary_key=True),
            sa.Column("created_at", sa.Float, nullable=False),
            sa.Column("request_json", sa.Text, nullable=False),
            sa.Column("plan_json", sa.Text, nullable=False),
        )
    if "jobs" not in have:
        op.create_table(
            "jobs",
            sa.Column("id", sa.String(64), primary_key=True),
            sa.Column("kind", sa.String(32), nullable=False),
            sa.Column("status", sa.String(16), nullable=False),
            sa.Column("stage", sa.String(200), nullable=False, server_default=""),
            sa.Column("progress", sa.Float, nullable=False, server_default="0"),
            sa.Column("created_at", sa.Float, nullable=False),
            sa.Column("updated_at", sa.Float, nullable=False),
            sa.Column("request_json", sa.Text, nullable=False),
            sa.Column("error_json", sa.Text),
            sa.Column("plan_id", sa.String(64)),
        )


def downgrade() -> None:
    op.drop_table("jobs")
    op.drop_table("plans")
