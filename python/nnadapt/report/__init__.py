"""Reports: the document model (headings, tables, figures) rendered to HTML and Markdown, and the figures."""
